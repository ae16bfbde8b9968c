"""Tests of soie.figures; a package, so a test module may share its name with another folder's."""
