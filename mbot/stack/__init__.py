"""The whole stack: its processes described once (`processes`), put on the simulated bus (`nodes`), launched live
(`launch`), run in one simulated process (`headless`), and with faults injected (`faults`)."""
