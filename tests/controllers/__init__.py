"""External controllers for the conformance kit's tests (run as processes, not imported)."""
