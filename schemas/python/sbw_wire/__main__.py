"""`python3 -m sbw_wire`: prints the golden vectors (schemas/tests/golden.rs checks them)."""

from sbw_wire import golden_lines

for line in golden_lines():
    print(line)
