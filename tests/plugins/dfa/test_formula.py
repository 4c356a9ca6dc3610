"""The shared LTLf front end: parsing does not import ltlf2dfa's sympy-based MONA driver."""

import subprocess
import sys

PROBE = """
import sys
from nnltl_plugins.dfa.formula import parse_formula
parse_formula("F (a & X b)")
print("sympy" in sys.modules)
import ltlf2dfa.ltlf2dfa as driver            # a use of the driver loads the real module
print(callable(driver.ter2symb), "sympy" in sys.modules)
from ltlf2dfa.parser.ltlf import LTLfParser
print("MONA_DFA" in LTLfParser()("F a").to_dfa())
"""


def test_parsing_does_not_import_sympy_and_the_driver_loads_on_use():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True", "True", "True"]
