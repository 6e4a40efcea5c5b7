"""BotGUI: the matplotlib viewer of the stack."""
