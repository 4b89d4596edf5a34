"""stratcli: planning contact-rich manipulation as a walk over strata."""

__version__ = "0.1.0"
