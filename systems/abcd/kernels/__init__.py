"""The abstraction's compiled kernels and the synthesis' fixed-point implementations.

compiled_field (``CompiledField``: a plant's f with its numba kernel of Algorithm 4;
kernel_source writes the kernel's text from the plant's Expressions into
kernel_template), tally_kernel (closes a chunk of posts), compiled_game + game_kernel (the
compiled reach and safety fixed points) and numpy_game (the same fixed points on summed-area
tables), product_game (the compiled fixed points on the product with an automaton, one set
per automaton state, and the Büchi nested fixed point), numba_threads (numba's fork-safe
threading layer and the lock around every parallel launch).
"""
