"""The robot cell description: arm URDFs and the cell composer (config/cell.yaml)."""
