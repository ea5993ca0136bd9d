"""Run directories: writing them (record), reading them and drawing their figures (report)."""
