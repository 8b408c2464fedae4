"""The one object vocabulary (disco_core.vocabulary) is consistent with what reads it: the reasoner's
part concepts, conventions and recogniser, and the perception's colour names. The simulator's side
(sim_bridge re-exports the same objects) is in test_sim_scene, the grasp tasks' in test_grasp_tasks."""
import numpy as np

from disco_core import vocabulary as V
from disco_core.perception.color import color_name, name_pixel_colors
from disco_core.reasoning import categories, language, offline


def test_families_are_the_benchmark_four_then_the_distractors():
    assert V.BENCHMARK_FAMILIES == ("mug", "bottle", "hammer", "fork")
    assert V.DISTRACTOR_FAMILIES == ("box", "can")
    assert V.ALL_FAMILIES == V.BENCHMARK_FAMILIES + V.DISTRACTOR_FAMILIES
    assert len(set(V.ALL_FAMILIES)) == len(V.ALL_FAMILIES)


def test_every_family_has_parts_nouns_prototypes_and_part_concepts():
    for table in (V.FAMILY_PARTS, V.OBJECT_WORDS, language.OBJECT_PROTOTYPES, language.PART_CONCEPTS):
        assert tuple(table) == V.ALL_FAMILIES
    for fam in V.ALL_FAMILIES:
        assert V.FAMILY_PARTS[fam] and len(set(V.FAMILY_PARTS[fam])) == len(V.FAMILY_PARTS[fam]), fam
        assert fam in V.OBJECT_WORDS[fam], fam   # the family's own name is one of its nouns


def test_every_part_concept_is_read_on_every_family():
    for fam, concepts in language.PART_CONCEPTS.items():
        assert set(concepts) == set(V.PART_WORDS), fam


def test_the_reasoner_names_exactly_each_benchmark_familys_parts():
    """A part word never means a part the simulated object lacks, and every part can be named."""
    for fam in V.BENCHMARK_FAMILIES:
        named = {p for p in language.PART_CONCEPTS[fam].values() if p is not None}
        assert named == set(V.FAMILY_PARTS[fam]), fam
        for part in V.FAMILY_PARTS[fam]:
            assert language.family_part(fam, part) == part, (fam, part)


def test_the_conventions_hold_parts_the_families_have():
    for intent, by_family in offline.CONVENTIONS.items():
        assert tuple(by_family) == V.BENCHMARK_FAMILIES, intent
        for fam, parts in by_family.items():
            assert set(parts) <= set(V.FAMILY_PARTS[fam]), (intent, fam, parts)


def test_the_recogniser_scores_every_family():
    rng = np.random.default_rng(0)
    cloud = rng.uniform(-0.03, 0.03, (400, 3)) + [0.5, 0.0, 0.05]
    _, _, scores = categories.recognise(cloud)
    assert set(scores) == set(V.ALL_FAMILIES)


def test_no_word_names_two_things():
    owner = {}
    for table in (V.OBJECT_WORDS, V.COLOR_WORDS, V.PART_WORDS):
        for key, words in table.items():
            for w in words:
                assert w not in owner, f"{w!r} is both {owner[w]} and {key}"
                owner[w] = key


def test_every_colour_has_its_name_and_words_and_perception_names_the_palette():
    assert V.COLOR_NAMES == tuple(V.PALETTE) + ("gray",)
    assert set(V.COLOR_WORDS) == set(V.COLOR_NAMES)
    for name, words in V.COLOR_WORDS.items():
        assert name in words, name
    rgb = np.array(list(V.PALETTE.values()))
    assert list(name_pixel_colors(rgb)) == list(V.PALETTE)
    for name, c in V.PALETTE.items():
        assert color_name(np.tile(c, (50, 1)))[0] == name, name


def test_perception_gives_only_vocabulary_colour_names():
    grid = np.linspace(0.0, 1.0, 11)
    rgb = np.stack(np.meshgrid(grid, grid, grid), -1).reshape(-1, 3)
    assert set(name_pixel_colors(rgb)) == set(V.COLOR_NAMES)

