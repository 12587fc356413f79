"""Closed loops (DiagramBuilder) and what runs them: Monte-Carlo simulation and animation.

closed_loop, tracking_judge, abcd_loop, abcd_spec_loop, disturbance   closed-loop builders and
                judges (abcd_spec_loop: automaton-carrying controllers, judged on the specification)
monte_carlo/    the Monte-Carlo runner, its records, inputs and backends (its own docstring)
animation/      Meshcat replays of runs, recorded to standalone HTML
initial_states, region_of_attraction, worst_case, graphviz   samples, radii, disturbances, plots
"""
