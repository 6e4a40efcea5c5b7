"""The stack's processes described once (`processes`) and put on the simulated bus (`nodes`)."""
