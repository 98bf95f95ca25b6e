"""How a link gene is keyed (docs/spec.md §1): one int64, src in the high bits.

Ids are validated to be non-negative and far below 2**31, so the keys sort
exactly like (src, dst) pairs. The genome values (:mod:`swarmevo.genome.genes`)
and the compiled operators (:mod:`swarmevo.genome.kernels`) both build keys,
so the layout lives here, below both.
"""

#: src ids go in the bits above this shift, dst ids below it
SHIFT = 32
#: the largest node id a genome may hold
MAX_ID = 2**31 - 1
