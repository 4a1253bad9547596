"""Post-processing of solved states: measurements a study reports (shapes, modes, creases).

Each module takes arrays (node positions, displacements, cell fields) and returns numbers;
none of them solves anything or imports the transport.
"""
