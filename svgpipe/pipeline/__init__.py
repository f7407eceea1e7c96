"""svgpipe.pipeline"""
