"""Sweep definitions shipped with armgen (``armgen sweep paper_design``)."""
