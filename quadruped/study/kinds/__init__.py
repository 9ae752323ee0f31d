"""The study kinds whose runs are drafted from the study's own tables (quadruped.study.kinds.draft):
single, grid, ramp, return_map and nested, one module each. Each module registers its kind in
quadruped.study.registry.KINDS when imported (registry.MODULES names them, in that order)."""
