"""Evaluation of the library against real logs: held-out protocols, scan matching and
localization scored against reference poses. The library never imports this package (a test
checks it); the command line and the demo do.
"""
