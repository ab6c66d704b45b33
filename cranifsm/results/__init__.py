"""What a run leaves: the tick table and event log (``table``) and the DESIGN.md section 5 summary
(``summary``)."""
