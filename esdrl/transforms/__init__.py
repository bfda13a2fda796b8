"""Time variation of the plants as TorchRL Transforms."""
