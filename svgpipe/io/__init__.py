"""svgpipe.io"""
