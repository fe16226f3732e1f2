"""DuoDance training side: data, model, diffusion, export, evaluation.

The contract with the Rust server is docs/contracts.md (repository root).
"""
