"""svgpipe.stages"""
