"""The taxel-configuration study of the dissertation's Table 4.1."""
