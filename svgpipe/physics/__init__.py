"""svgpipe.physics"""
