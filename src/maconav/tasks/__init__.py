"""Ground-truth side: suites, levels, the oracle and the judge. Agents never import this."""
