"""frogcli: the perception stack of a guide robot that meets people in public places."""

__version__ = "0.1.0"
