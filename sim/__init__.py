"""headroom's simulation side: scenario -> head -> room -> mixture -> metrics -> report."""

__version__ = "0.1.0"
