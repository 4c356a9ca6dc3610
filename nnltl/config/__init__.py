"""Reading the config: the project's paths and output folders, stage instantiation, config nodes as plain values, the
process environment."""
