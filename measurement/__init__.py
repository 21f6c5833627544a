"""The measurement plane: what a meter at bus M sees, and how controllers rebuild delta, omega."""
