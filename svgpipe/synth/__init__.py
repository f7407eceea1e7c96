"""svgpipe.synth"""
