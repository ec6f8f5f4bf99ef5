"""The AgileX Limo PRO: serial protocol, emulator and the serial Robot adapter."""
