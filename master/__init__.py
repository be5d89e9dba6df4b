"""The generic co-simulation master: FMU slaves over fmpy, system structure, algorithms, execution, observers, CLI."""
