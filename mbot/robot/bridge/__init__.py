"""The bridge between today's MBot control board (an RP2040 on USB serial) and this stack's LCM channels."""
