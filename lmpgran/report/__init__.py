"""The paper's numbers from real runs: plans, measurements, verdicts and the Markdown report."""
