"""Master scripts: experiment plans that read top to bottom."""
