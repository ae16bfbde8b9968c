"""Tests of soie.sim; a package, so a test module may share its name with another folder's."""
