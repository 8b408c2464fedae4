# Evaluation set of the offline keyframe reasoner (`disco eval reasoner`).
# The paper's grasp tasks (Table "task descriptions": seen = demonstrated, unseen = new wording),
# each with paraphrases written as an operator might say them. `expect`: the ground-truth part(s)
# the keyframe must lie within 3 cm of (any of them); `side`: the keyframe must also lie on that
# side of the object as seen in the front view. `{color}` is filled with the target's colour from
# the scene description (used where a scene holds two objects of the family).
# A test checks that none of these sentences appears verbatim in the reasoner's vocabulary/rules.
tasks:
  - family: mug
    task: grasp the mug rim (top)
    split: seen
    expect: [rim]
    instructions:
      - grasp the mug rim
      - grasp the mug by its top
      - hold the cup by the lip
      - Could you take the mug by the rim, please?
      - pinch the edge of the coffee cup
      - grab the {color} mug at the top
  - family: mug
    task: grasp the mug handle
    split: seen
    expect: [handle]
    instructions:
      - grasp the mug handle
      - pick the cup up by its handle
      - hold the mug by the handle
      - take hold of the teacup's handle
      - I want you to grip the handle of the {color} mug
  - family: mug
    task: give me the mug
    split: unseen
    expect: [body, rim]
    instructions:
      - give me the mug
      - hand me the cup
      - pass the coffee mug over to me
      - could you bring me the {color} mug
      - Please hand the mug to me so I can take it by the handle
  - family: mug
    task: grasp the mug bottom
    split: unseen
    expect: [bottom]
    instructions:
      - grasp the mug bottom
      - hold the cup near its base
      - take the mug by the underside
      - grab the lower part of the mug
  - family: bottle
    task: grasp the bottle on the left side
    split: seen
    expect: [body]
    side: left
    instructions:
      - grasp the bottle on the left side
      - hold the bottle from its left
      - grab the left-hand side of the water bottle
      - take the {color} bottle by its left side
  - family: bottle
    task: grasp the bottle on the right side
    split: seen
    expect: [body]
    side: right
    instructions:
      - grasp the bottle on the right side
      - hold the flask on its right
      - grab the bottle from the right-hand side
      - approach the bottle's right side and grasp it
  - family: bottle
    task: lift the bottle
    split: unseen
    expect: [body]
    instructions:
      - lift the bottle
      - raise the bottle off the table
      - lift up the {color} bottle
      - Can you hoist that bottle?
  - family: bottle
    task: grasp the bottle bottom
    split: unseen
    expect: [bottom]
    instructions:
      - grasp the bottle bottom
      - hold the bottle at its base
      - take the flask by the bottom
      - grip the bottle near the foot
  - family: hammer
    task: grasp the hammer handle
    split: seen
    expect: [handle]
    instructions:
      - grasp the hammer handle
      - hold the hammer by its grip
      - grab the shaft of the hammer
      - take the {color} hammer by the handle
  - family: hammer
    task: grasp the hammer head
    split: seen
    expect: [head]
    instructions:
      - grasp the hammer head
      - hold the hammer by the head
      - grab the metal end of the mallet
      - pick up the hammer by its striking end
  - family: hammer
    task: use the hammer
    split: unseen
    expect: [handle]
    instructions:
      - use the hammer
      - I need to drive a nail, grab the hammer so you can use it
      - pick up the hammer to hammer something
      - take the hammer and get ready to use it
  - family: hammer
    task: hand over the hammer
    split: unseen
    expect: [head]
    instructions:
      - hand over the hammer
      - give me the hammer
      - pass me the {color} hammer
      - bring the hammer to me, handle first
  - family: fork
    task: grasp the fork handle
    split: seen
    expect: [handle]
    instructions:
      - grasp the fork handle
      - hold the fork by its handle
      - grab the {color} fork by the grip
      - take the fork by the handle, not the tines
  - family: fork
    task: grasp the fork head
    split: seen
    expect: [head]
    instructions:
      - grasp the fork head
      - hold the fork by the tines
      - grab the prongs of the fork
      - take the fork at its head
  - family: fork
    task: pick up the fork
    split: unseen
    expect: [handle]
    instructions:
      - pick up the fork
      - pick the {color} fork up
      - collect the fork from the table
      - Pick up the fork without touching the tines
  - family: fork
    task: hand over the fork
    split: unseen
    expect: [head]
    instructions:
      - hand over the fork
      - give me the fork
      - pass the fork to me
      - hand me the {color} fork so I can hold its handle
# Instructions that must fail with a clear error and no keyframe.
negatives:
  - instruction: grasp the yellow mug
    scene: {families: [mug, bottle], colors: [red, blue]}
    error: NO_SUCH_OBJECT
  - instruction: hand me the green hammer
    scene: {families: [hammer, fork], colors: [blue, green]}
    error: NO_SUCH_OBJECT
  - instruction: pick up the bottle
    scene: {families: [mug, fork], colors: [white, orange]}
    error: NO_SUCH_OBJECT
  - instruction: grasp the banana
    scene: {families: [mug], colors: [red]}
    error: NO_SUCH_OBJECT
  - instruction: grasp the mug
    scene: {families: [mug, mug], colors: [red, blue]}
    error: AMBIGUOUS_OBJECT
