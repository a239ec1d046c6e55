"""The controllers a researcher would use instead: model-based references and baselines."""
