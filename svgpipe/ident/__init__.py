"""svgpipe.ident"""
