"""Dog motion data: the dataset format, importers, retargeting to ANYmal-D and a synthetic gait library."""
