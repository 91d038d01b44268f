"""What both solvers and the coupling share: the stage machinery (a stage, the step context,
the phases and the registry of the fields stages exchange) and the project's error types.

Imports numpy only; sph/, fem/, meshes/ and coupling/ may all import it.
"""
