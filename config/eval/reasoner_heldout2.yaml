# Second held-out wording set, written after the fix that followed the first held-out run and
# committed BEFORE its own first run; reported as it came out. Same format as reasoner_instructions.yaml.
tasks:
  - family: mug
    task: grasp the mug rim (top)
    split: seen
    expect: [rim]
    instructions:
      - put your fingers on the rim of the mug
      - grasp the cup's opening from above
      - hold the {color} mug at the lip, not by the handle
  - family: mug
    task: grasp the mug handle
    split: seen
    expect: [handle]
    instructions:
      - lift the mug using its handle
      - the handle of the coffee mug, grab it there
      - hook the handle of the {color} cup
  - family: mug
    task: give me the mug
    split: unseen
    expect: [body, rim]
    instructions:
      - pass over the mug, I'll take the handle
      - can you give me that coffee cup
      - fetch me the {color} cup
  - family: mug
    task: grasp the mug bottom
    split: unseen
    expect: [bottom]
    instructions:
      - support the mug from its bottom
      - grasp the base of the {color} mug
      - take the mug low down by its foot
  - family: bottle
    task: grasp the bottle on the left side
    split: seen
    expect: [body]
    side: left
    instructions:
      - hold the bottle by its left side
      - grasp the {color} flask on the left
      - put the gripper on the left flank of the bottle
  - family: bottle
    task: grasp the bottle on the right side
    split: seen
    expect: [body]
    side: right
    instructions:
      - take the bottle by its right flank
      - grab the water bottle from its right side
      - right side of the bottle, grasp it there
  - family: bottle
    task: lift the bottle
    split: unseen
    expect: [body]
    instructions:
      - lift the flask straight up
      - hoist the {color} bottle
      - raise up the bottle carefully
  - family: bottle
    task: grasp the bottle bottom
    split: unseen
    expect: [bottom]
    instructions:
      - grasp the bottle down at its base
      - hold the {color} bottle at the bottom
      - take the flask from below
  - family: hammer
    task: grasp the hammer handle
    split: seen
    expect: [handle]
    instructions:
      - wrap the fingers around the hammer's shaft
      - hold the {color} hammer by its handle
      - take the mallet at the grip end
  - family: hammer
    task: grasp the hammer head
    split: seen
    expect: [head]
    instructions:
      - pinch the head of the hammer
      - hold the {color} mallet by its steel head
      - grab the hammer head, avoiding the handle
  - family: hammer
    task: use the hammer
    split: unseen
    expect: [handle]
    instructions:
      - get the hammer ready for hammering
      - wield the {color} hammer
      - hold the hammer the way you would to use it
  - family: hammer
    task: hand over the hammer
    split: unseen
    expect: [head]
    instructions:
      - pass the mallet to me
      - hand the {color} hammer over, I'll hold the handle
      - bring me that hammer please
  - family: fork
    task: grasp the fork handle
    split: seen
    expect: [handle]
    instructions:
      - take the fork by the grip
      - hold the {color} fork by its handle end
      - grasp the handle of the table fork
  - family: fork
    task: grasp the fork head
    split: seen
    expect: [head]
    instructions:
      - take the fork by its prongs
      - grab the {color} fork at the tines
      - hold the head of the fork
  - family: fork
    task: pick up the fork
    split: unseen
    expect: [handle]
    instructions:
      - pick up the {color} fork
      - take the fork off the table
      - pick up the fork and don't touch the tines
  - family: fork
    task: hand over the fork
    split: unseen
    expect: [head]
    instructions:
      - hand the fork to me
      - give me that {color} fork
      - pass the fork over so I can use it
negatives:
  - instruction: lift the orange hammer
    scene: {families: [hammer, bottle], colors: [blue, orange]}
    error: NO_SUCH_OBJECT
  - instruction: hand me the knife
    scene: {families: [fork, mug], colors: [red, green]}
    error: NO_SUCH_OBJECT
