# Held-out wording for `disco eval reasoner --instructions config/eval/reasoner_heldout.yaml`.
# Written after the reasoner's rules were frozen and committed BEFORE its first run; its result is
# reported as it came out (no rule was changed for it). Same format as reasoner_instructions.yaml.
tasks:
  - family: mug
    task: grasp the mug rim (top)
    split: seen
    expect: [rim]
    instructions:
      - seize the mug around its upper edge
      - I'd like you to clamp onto the brim of the cup
      - get the mug from above, fingers on the rim
  - family: mug
    task: grasp the mug handle
    split: seen
    expect: [handle]
    instructions:
      - go for the handle of the mug
      - the cup should be held by its ear
      - clutch the {color} cup's handle
  - family: mug
    task: give me the mug
    split: unseen
    expect: [body, rim]
    instructions:
      - I'm thirsty, bring me that cup
      - may I have the mug please
      - deliver the {color} mug to me
  - family: mug
    task: grasp the mug bottom
    split: unseen
    expect: [bottom]
    instructions:
      - hold the mug low, right at the base
      - take the cup from underneath
      - grab the very bottom of the mug
  - family: bottle
    task: grasp the bottle on the left side
    split: seen
    expect: [body]
    side: left
    instructions:
      - squeeze the left flank of the bottle
      - from the left, take hold of the bottle
      - go to the bottle's left-hand side
  - family: bottle
    task: grasp the bottle on the right side
    split: seen
    expect: [body]
    side: right
    instructions:
      - seize the bottle at its right side
      - come in from the right and hold the bottle
      - clasp the right side of the {color} bottle
  - family: bottle
    task: lift the bottle
    split: unseen
    expect: [body]
    instructions:
      - raise that flask up
      - lift the {color} bottle a few centimetres
      - elevate the bottle off the surface
  - family: bottle
    task: grasp the bottle bottom
    split: unseen
    expect: [bottom]
    instructions:
      - hold the bottle at the very bottom
      - grip the base of the flask
      - take the bottle low, near its foot
  - family: hammer
    task: grasp the hammer handle
    split: seen
    expect: [handle]
    instructions:
      - get a firm hold on the hammer's handle
      - hold the mallet by the wooden shaft
      - take the hammer by its grip, not the head
  - family: hammer
    task: grasp the hammer head
    split: seen
    expect: [head]
    instructions:
      - grab the hammer right at its head
      - clamp the heavy end of the hammer
      - take hold of the mallet head
  - family: hammer
    task: use the hammer
    split: unseen
    expect: [handle]
    instructions:
      - I want to drive in a nail with the hammer, take it the way you would use it
      - operate the {color} hammer
      - use the mallet on the nail
  - family: hammer
    task: hand over the hammer
    split: unseen
    expect: [head]
    instructions:
      - can I have the hammer
      - offer me the hammer so that I can grab its handle
      - give the {color} hammer to me
  - family: fork
    task: grasp the fork handle
    split: seen
    expect: [handle]
    instructions:
      - hold the fork at the end of its handle
      - take the {color} fork by the stem
      - grab the fork's handle
  - family: fork
    task: grasp the fork head
    split: seen
    expect: [head]
    instructions:
      - grasp the fork where the tines are
      - pinch the fork's prongs
      - hold the fork by the pointy end
  - family: fork
    task: pick up the fork
    split: unseen
    expect: [handle]
    instructions:
      - pick that fork up off the table
      - take the {color} fork
      - retrieve the fork
  - family: fork
    task: hand over the fork
    split: unseen
    expect: [head]
    instructions:
      - pass me that fork
      - let me have the fork
      - give the fork to me so I can eat
negatives:
  - instruction: pick up the purple bottle
    scene: {families: [bottle, mug], colors: [green, white]}
    error: NO_SUCH_OBJECT
  - instruction: grab the spoon
    scene: {families: [fork], colors: [red]}
    error: NO_SUCH_OBJECT
