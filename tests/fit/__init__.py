"""Tests of soie.fit; a package, so a test module may share its name with another folder's."""
