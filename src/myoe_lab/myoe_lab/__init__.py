"""The lab: experiments (evaluate, sweep, report, bc_floor, ablation), benchmarks and their
helpers, apart from the product (myoe_agent's nodes and launching tools)."""
