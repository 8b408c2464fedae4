# Composed-reference wording set (issue 13), written and committed BEFORE its first run, kept apart
# from the rules' development sentences (test/test_reasoner_references.py). Every task names its
# scene (sim_bridge SceneSpec families + colours, positions drawn per seed) and the object that is
# meant, as a selector over GROUND TRUTH that `disco eval reasoner --instructions` evaluates:
#   target: {family, color, not_color: [..], not_family: [..],
#            rank: {by: left|right|near|far|front|back|big|small|tall, k: 1},
#            relation: {kind: left_of|right_of|behind|in_front_of|next_to, anchor: {family, color}}}
# Spatial words: REP 103 base frame seen by an operator standing behind the robot (left = +y,
# behind / at the back = +x, farther from the robot); "you" = the robot base. A trial whose scene does
# not separate the meant object clearly (3 cm in position, 10 % in size) is counted as "unclear", not
# scored. `expect`: parts the keyframe may lie on (3 cm); `error`: the error code expected instead.
composed:
  # ---------------------------------------------------------------- single-clause
  - category: single-clause
    scene: {families: [mug, mug, bottle], colors: [red, blue, green]}
    target: {family: mug, color: blue}
    expect: [body, rim, handle]
    instructions:
      - pick up the blue mug
      - grab the blue cup
      - lift the blue coffee mug
      - take hold of the blue mug
      - grasp the navy cup
  - category: single-clause
    scene: {families: [mug, mug, bottle], colors: [red, blue, green]}
    target: {family: mug, color: red}
    expect: [handle]
    instructions:
      - grasp the red mug by its handle
      - hold the red cup at the handle
      - take the crimson mug by the handle
  - category: single-clause
    scene: {families: [bottle, bottle, mug], colors: [yellow, purple, white]}
    target: {family: bottle, color: purple}
    expect: [neck]
    instructions:
      - grab the purple bottle by the neck
      - hold the violet bottle at its neck
      - take the purple flask by its neck
  - category: single-clause
    scene: {families: [bottle, bottle, mug], colors: [yellow, purple, white]}
    target: {family: bottle, color: yellow}
    expect: [body, neck]
    instructions:
      - lift the yellow bottle
      - pick up the yellow water bottle
      - raise the golden bottle off the table
  - category: single-clause
    scene: {families: [fork, fork, hammer], colors: [orange, white, blue]}
    target: {family: fork, color: white}
    expect: [handle]
    instructions:
      - pick up the white fork
      - grab the white fork by the handle
      - take the white dinner fork
  - category: single-clause
    scene: {families: [fork, fork, hammer], colors: [orange, white, blue]}
    target: {family: fork, color: orange}
    expect: [head]
    instructions:
      - hand me the orange fork
      - pass me the orange fork please
      - give me the orange fork
  - category: single-clause
    scene: {families: [hammer, hammer], colors: [green, red]}
    target: {family: hammer, color: green}
    expect: [handle]
    instructions:
      - pick up the green hammer
      - grab the green mallet by the handle
      - lift the green hammer
  - category: single-clause
    scene: {families: [hammer, hammer], colors: [green, red]}
    target: {family: hammer, color: red}
    expect: [head]
    instructions:
      - hold the red hammer by its head
      - grasp the head of the red hammer
      - hand over the red hammer
  - category: single-clause
    scene: {families: [mug, bottle, fork], colors: [yellow, blue, black]}
    target: {family: bottle}
    expect: [body, neck]
    instructions:
      - pick up the bottle
      - grab the flask
      - lift the water bottle
  - category: single-clause
    scene: {families: [mug, bottle, fork], colors: [yellow, blue, black]}
    target: {family: mug}
    expect: [rim]
    instructions:
      - grasp the mug by the rim
      - hold the cup at its lip
  # ---------------------------------------------------------------- negated attribute
  - category: negated attribute
    scene: {families: [fork, fork], colors: [black, orange]}
    target: {family: fork, not_color: [black]}
    expect: [handle]
    instructions:
      - pick up the fork that is not black
      - grab the non-black fork
      - take the fork which isn't black
      - lift the fork that's not black
      - grasp the fork that is not the black one
  - category: negated attribute
    scene: {families: [mug, mug], colors: [red, green]}
    target: {family: mug, not_color: [red]}
    expect: [body, rim, handle]
    instructions:
      - pick up the mug that isn't red
      - grab the non-red mug
      - take the cup that is not red
      - lift the mug which is not red
  - category: negated attribute
    scene: {families: [mug, mug, mug], colors: [red, green, blue]}
    target: {family: mug, not_color: [red, green]}
    expect: [body, rim, handle]
    instructions:
      - pick up the mug that is neither red nor green
      - grab the cup that isn't red or green
      - take the mug that is not red and not green
  - category: negated attribute
    scene: {families: [bottle, bottle], colors: [white, blue]}
    target: {family: bottle, not_color: [white]}
    expect: [body, neck]
    instructions:
      - lift the bottle that isn't white
      - pick up the non-white bottle
      - grab the bottle which is not white
      - take the flask that's not the white one
  - category: negated attribute
    scene: {families: [hammer, hammer], colors: [yellow, purple]}
    target: {family: hammer, not_color: [yellow]}
    expect: [handle]
    instructions:
      - pick up the hammer that is not yellow
      - grab the non-yellow hammer
      - take the mallet which isn't yellow
  - category: negated attribute
    scene: {families: [fork, fork, mug], colors: [green, blue, red]}
    target: {family: fork, not_color: [green]}
    expect: [head]
    instructions:
      - hand me the fork that isn't green
      - pass me the non-green fork
      - give me the fork that is not green
  # ---------------------------------------------------------------- exclusion
  - category: exclusion
    scene: {families: [mug, bottle], colors: [red, green]}
    target: {family: bottle}
    expect: [body, neck]
    instructions:
      - pick up anything but the mug
      - grab anything except the mug
      - take whatever is not the mug
      - lift something other than the cup
      - grasp any object apart from the mug
  - category: exclusion
    scene: {families: [bottle, bottle, mug], colors: [blue, yellow, red]}
    target: {family: bottle, color: yellow}
    expect: [body, neck]
    instructions:
      - not the blue bottle, the other one
      - pick up the other bottle, not the blue one
      - grab the bottle that isn't the blue one
      - take the bottle other than the blue one
  - category: exclusion
    scene: {families: [fork, hammer], colors: [white, black]}
    target: {family: hammer}
    expect: [handle]
    instructions:
      - pick up anything but the fork
      - grab everything except the fork, whatever is left
      - take the object that is not the fork
      - lift the thing other than the fork
  - category: exclusion
    scene: {families: [mug, mug, fork], colors: [purple, orange, blue]}
    target: {family: mug, color: orange}
    expect: [body, rim, handle]
    instructions:
      - not the purple mug, the other one
      - grab the other mug, not the purple one
      - take the mug, but not the purple one
      - pick up any mug except the purple one
  - category: exclusion
    scene: {families: [hammer, mug], colors: [red, white]}
    target: {family: mug}
    expect: [body, rim, handle]
    instructions:
      - anything but the hammer
      - pick up whatever isn't the hammer
      - grab something that is not the mallet
      - avoid the hammer and grab the other object
  # ---------------------------------------------------------------- relation
  - category: relation
    scene: {families: [mug, mug, bottle], colors: [red, blue, green]}
    target: {family: mug, relation: {kind: next_to, anchor: {family: bottle}}}
    expect: [body, rim, handle]
    instructions:
      - pick up the mug next to the bottle
      - grab the mug beside the bottle
      - take the cup closest to the bottle
      - lift the mug nearest the bottle
      - grasp the mug by the bottle
  - category: relation
    scene: {families: [fork, fork, hammer], colors: [black, white, red]}
    target: {family: fork, relation: {kind: left_of, anchor: {family: hammer}}}
    expect: [handle]
    instructions:
      - pick up the fork left of the hammer
      - grab the fork to the left of the hammer
      - take the fork on the left of the mallet
  - category: relation
    scene: {families: [fork, fork, hammer], colors: [black, white, red]}
    target: {family: fork, relation: {kind: right_of, anchor: {family: hammer}}}
    expect: [handle]
    instructions:
      - pick up the fork right of the hammer
      - grab the fork to the right of the hammer
      - take the fork on the right-hand side of the hammer
  - category: relation
    scene: {families: [bottle, bottle, mug], colors: [purple, orange, yellow]}
    target: {family: bottle, relation: {kind: behind, anchor: {family: mug}}}
    expect: [body, neck]
    instructions:
      - pick up the bottle behind the mug
      - grab the bottle that is behind the cup
      - take the bottle further back than the mug
  - category: relation
    scene: {families: [bottle, bottle, mug], colors: [purple, orange, yellow]}
    target: {family: bottle, relation: {kind: in_front_of, anchor: {family: mug}}}
    expect: [body, neck]
    instructions:
      - pick up the bottle in front of the mug
      - grab the bottle that is in front of the cup
  - category: relation
    scene: {families: [mug, mug, mug], colors: [white, red, green]}
    target: {family: mug, rank: {by: near, k: 1}}
    expect: [body, rim, handle]
    instructions:
      - pick up the mug closest to you
      - grab the cup nearest to you
      - take the mug closest to the robot
      - lift the mug that is nearest to you
  - category: relation
    scene: {families: [mug, mug, mug], colors: [white, red, green]}
    target: {family: mug, rank: {by: far, k: 1}}
    expect: [body, rim, handle]
    instructions:
      - pick up the mug farthest from you
      - grab the cup furthest from the robot
      - take the mug that is farthest away from you
  - category: relation
    scene: {families: [mug, bottle, bottle], colors: [blue, red, black]}
    target: {family: bottle, relation: {kind: next_to, anchor: {family: mug}}}
    expect: [body, neck]
    instructions:
      - pick up the bottle next to the mug
      - grab the bottle beside the cup
      - take the bottle closest to the mug
  # ---------------------------------------------------------------- superlative / ordinal
  - category: superlative/ordinal
    scene: {families: [fork, fork, fork], colors: [red, blue, yellow]}
    target: {family: fork, rank: {by: left, k: 1}}
    expect: [handle]
    instructions:
      - pick up the leftmost fork
      - grab the fork furthest to the left
      - take the left-most fork
      - lift the fork on the far left
  - category: superlative/ordinal
    scene: {families: [fork, fork, fork], colors: [red, blue, yellow]}
    target: {family: fork, rank: {by: left, k: 2}}
    expect: [handle]
    instructions:
      - pick up the middle fork
      - grab the second fork from the left
      - take the second fork from the right
  - category: superlative/ordinal
    scene: {families: [mug, mug, mug], colors: [white, blue, green]}
    target: {family: mug, rank: {by: right, k: 1}}
    expect: [body, rim, handle]
    instructions:
      - pick up the rightmost mug
      - grab the mug furthest to the right
      - take the right-most cup
  - category: superlative/ordinal
    scene: {families: [bottle, bottle, bottle], colors: [green, purple, orange]}
    target: {family: bottle, rank: {by: right, k: 2}}
    expect: [body, neck]
    instructions:
      - pick up the second bottle from the right
      - grab the 2nd bottle from the right
  - category: superlative/ordinal
    scene: {families: [bottle, bottle, bottle], colors: [green, purple, orange]}
    target: {family: bottle, rank: {by: left, k: 1}}
    expect: [body, neck]
    instructions:
      - pick up the first bottle from the left
      - grab the bottle at the left end
  - category: superlative/ordinal
    scene: {families: [mug, mug], colors: [red, yellow]}
    target: {family: mug, rank: {by: big, k: 1}}
    expect: [body, rim, handle]
    instructions:
      - pick up the bigger mug
      - grab the larger cup
      - take the biggest mug
  - category: superlative/ordinal
    scene: {families: [mug, mug], colors: [red, yellow]}
    target: {family: mug, rank: {by: small, k: 1}}
    expect: [body, rim, handle]
    instructions:
      - pick up the smaller mug
      - grab the smallest cup
  - category: superlative/ordinal
    scene: {families: [bottle, bottle], colors: [blue, white]}
    target: {family: bottle, rank: {by: tall, k: 1}}
    expect: [body, neck]
    instructions:
      - pick up the taller bottle
      - grab the tallest bottle
  - category: superlative/ordinal
    scene: {families: [mug, mug, mug], colors: [white, blue, green]}
    target: {family: mug, rank: {by: back, k: 1}}
    expect: [body, rim, handle]
    instructions:
      - pick up the mug at the back
      - grab the rearmost cup
  - category: superlative/ordinal
    scene: {families: [hammer, hammer], colors: [blue, orange]}
    target: {family: hammer, rank: {by: right, k: 1}}
    expect: [handle]
    instructions:
      - pick up the right hammer
      - grab the hammer on the right
  # ---------------------------------------------------------------- plural / conjunction
  - category: plural-error
    scene: {families: [mug, mug, fork], colors: [red, blue, white]}
    error: UNSUPPORTED_INSTRUCTION
    instructions:
      - pick up both mugs
      - grab the mug and the fork
      - take all the mugs
      - lift the two cups
      - hand me the red mug and the blue mug
      - grab every mug
      - pick up the mugs
      - take both of the cups
      - grasp the fork as well as the mug
      - pick up the red mug together with the fork
  - category: plural-error
    scene: {families: [bottle, bottle, hammer], colors: [green, yellow, black]}
    error: UNSUPPORTED_INSTRUCTION
    instructions:
      - pick up both bottles
      - grab the bottle and the hammer
      - take all of the bottles
      - hand me the hammer and the green bottle
      - lift all the objects
  # ---------------------------------------------------------------- unlisted verbs of use
  - category: unlisted verbs of use
    scene: {families: [mug, bottle], colors: [white, blue]}
    target: {family: mug}
    expect: [handle]
    instructions:
      - sip coffee from the mug
      - drink from the cup
      - have a drink from the mug
  - category: unlisted verbs of use
    scene: {families: [fork, mug], colors: [yellow, red]}
    target: {family: fork}
    expect: [handle]
    instructions:
      - stir the soup with the fork
      - whisk the eggs with the fork
      - spear a tomato with the fork
      - dig into the cake with the fork
      - twirl the spaghetti with the fork
  - category: unlisted verbs of use
    scene: {families: [hammer, bottle], colors: [green, purple]}
    target: {family: hammer}
    expect: [handle]
    instructions:
      - whack the nail with the hammer
      - strike the chisel with the hammer
      - knock the peg in with the mallet
      - bang the post down with the hammer
      - pound the stake with the hammer
  - category: unlisted verbs of use
    scene: {families: [bottle, mug], colors: [green, yellow]}
    target: {family: bottle}
    expect: [body, neck]
    instructions:
      - water the plant with the bottle
      - fill my glass from the bottle
      - top up the glass from the flask
  - category: unlisted verbs of use
    scene: {families: [hammer, fork], colors: [blue, white]}
    target: {family: hammer}
    expect: [head]
    instructions:
      - lend me the hammer
      - let the carpenter have the hammer
      - present the mallet to the guest
  - category: unlisted verbs of use
    scene: {families: [fork, bottle], colors: [black, red]}
    target: {family: fork}
    expect: [head]
    instructions:
      - lend me the fork
      - put the fork in my hand
