# render module: see the README for its contract.
