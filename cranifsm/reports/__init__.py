"""Reports of runs, read from their tick tables or recordings: nothing here runs a procedure.

- ``traces``: the forces a plot draws and the milling samples a box plot draws, thinned from a tick table;
- ``report``: a recording's summary recomputed (as ``simulate --json`` printed it), a table of several,
  their plots (``cranifsm report``);
- ``plots``: the figures (a run's forces, Fig. 4 and Fig. 5 of a campaign, box plots), with matplotlib
  imported only here.
"""
