# fitting module: see the README for its contract.
