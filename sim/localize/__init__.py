"""Localisation and tracking of talkers with the head-mounted array (issue 21)."""
