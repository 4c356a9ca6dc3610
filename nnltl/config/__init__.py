"""Reading the config: the project's paths and output folders, stage instantiation, the process environment."""
