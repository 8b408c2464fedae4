"""Evaluations: each module runs one of the tables (`disco eval <name>`) and writes its JSON, markdown and plots."""
