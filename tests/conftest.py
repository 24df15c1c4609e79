import os
import sys

# reference implementations used by the tests live beside them
sys.path.insert(0, os.path.dirname(__file__))
