"""voxray's fuzzing: coverage-guided targets (atheris) for every loader and for the API's
argument checks, a seed corpus made by a script, and a campaign of mutated files and hostile
argument sets run in child processes under memory and time limits."""
