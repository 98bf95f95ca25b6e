"""Files and documents (docs/design.md "Genome", "Files").

``files``: atomic writes, bounded JSON reads; ``schema``: the declarative
(pydantic) models of every document and wire message; ``codec``: from a
model to values, with one line naming a fault; ``genomes``: genome and
population files; ``robots``: one state codec for every on-board algorithm.
"""

from swarmevo.errors import GenomeFormatError
from swarmevo.io.files import (
    MAX_FILE_BYTES,
    TMP_MARK,
    atomic_write_bytes,
    parse_json,
    read_document,
)
from swarmevo.io.genomes import (
    GENOME_FORMAT,
    POPULATION_FORMAT,
    VERSION,
    Member,
    Population,
    desired_from_dict,
    genome_from_dict,
    genome_to_dict,
    layout_from_dict,
    layout_to_dict,
    load_genome,
    load_population,
    population_from_dict,
    population_to_dict,
    record_from_dict,
    record_to_dict,
    save_genome,
    save_population,
)
from swarmevo.io.robots import (
    ISLAND_FORMAT,
    MEDEA_FORMAT,
    MU1_FORMAT,
    island_state_from_dict,
    island_state_to_dict,
    medea_state_to_dict,
    mu1_state_to_dict,
    robot_state_from_dict,
    robot_state_to_dict,
)
from swarmevo.io.schema import MAX_ID_SPACE, MAX_INPUTS, MAX_LINKS, MAX_NODES, MAX_OUTPUTS

__all__ = ["GENOME_FORMAT", "ISLAND_FORMAT", "MAX_FILE_BYTES", "MAX_ID_SPACE", "MAX_INPUTS",
           "MAX_LINKS", "MAX_NODES", "MAX_OUTPUTS", "MEDEA_FORMAT", "MU1_FORMAT",
           "POPULATION_FORMAT", "TMP_MARK", "VERSION", "GenomeFormatError", "Member",
           "Population", "atomic_write_bytes", "desired_from_dict", "genome_from_dict", "genome_to_dict",
           "island_state_from_dict", "island_state_to_dict", "layout_from_dict",
           "layout_to_dict", "load_genome", "load_population", "medea_state_to_dict",
           "mu1_state_to_dict", "parse_json", "population_from_dict", "population_to_dict",
           "read_document", "record_from_dict", "record_to_dict", "robot_state_from_dict",
           "robot_state_to_dict", "save_genome", "save_population"]
