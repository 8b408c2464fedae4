# The paper's 16 grasp-pose tasks (DISCO, appendix table "Language Task Descriptions",
# tab:task_descriptions): 4 per family, 8 seen (the part or side is named) and 8 unseen (new
# parts or indirect intents). Loaded by disco_core.grasps.tasks.load_tasks; docs/diffusion.md
# "Paper tasks" has the table and the conventions.
#
# Per task: name (slug), instruction (the paper's wording), family, split (seen | unseen), clarity
# (the paper's keyframe-quality tags: clear = part or side named; moderate = an intent whose part
# is conventional; ambiguous = an indirect intent), predicate and reason.
# Predicate kinds: holds_part {parts}: both fingers touch the same one of the parts; avoids_part
# {parts}: no finger touches them; approach_side {side, max_deg = 45}: the direction from the
# object to the hand (-TCP z) within max_deg of the side (base frame, the reasoner's reading:
# left = +y, right = -y, front = -x (near side), behind = +x, top = +z, bottom = -z);
# all_of / any_of {of: [...]}; a list is all_of. Every task also requires the physics trial's
# success (lifted and held through the shake).
#
# The intent parts agree with the offline reasoner's first preference
# (disco_core/reasoning/offline.py CONVENTIONS) and with config/eval/reasoner_instructions.yaml.
# Two-part tools: a task naming one part also excludes the other, so a grasp across the fork's
# neck or against the hammer's head counts for neither end. The hammer's handle runs through its
# head (its end face is flush with the head's outer face), so a head grasp may touch the handle.
tasks:
  # ------------------------------------------------------------------ mug
  - name: mug_rim
    instruction: Grasp the mug rim (top).
    family: mug
    split: seen
    clarity: clear
    predicate: {kind: holds_part, parts: [rim]}
    reason: The rim is named; both fingers on it (one inside the mug, one outside, or across it).
  - name: mug_handle
    instruction: Grasp the mug handle.
    family: mug
    split: seen
    clarity: clear
    predicate: {kind: holds_part, parts: [handle]}
    reason: The handle is named; a finger may also rest on the body where the handle meets it.
  - name: mug_give
    instruction: Give me the mug.
    family: mug
    split: unseen
    clarity: moderate
    predicate:
      - {kind: holds_part, parts: [body, rim]}
      - {kind: avoids_part, parts: [handle]}
    reason: >-
      A mug is handed over by its body or rim so that the receiver can take the free handle;
      a hand on the handle leaves the receiver nothing convenient to hold (the reasoner's
      hand_over convention, body first).
  - name: mug_bottom
    instruction: Grasp the mug bottom.
    family: mug
    split: unseen
    clarity: clear
    predicate: {kind: holds_part, parts: [bottom]}
    reason: The bottom is named; both fingers on the base disc.
  # ------------------------------------------------------------------ bottle
  - name: bottle_left
    instruction: Grasp the bottle on the left side.
    family: bottle
    split: seen
    clarity: clear
    predicate: {kind: approach_side, side: left, max_deg: 45}
    reason: >-
      The side is named, not a part: the hand comes from the bottle's left (+y, as the operator
      behind the robot sees it), any part, within 45 degrees.
  - name: bottle_right
    instruction: Grasp the bottle on the right side.
    family: bottle
    split: seen
    clarity: clear
    predicate: {kind: approach_side, side: right, max_deg: 45}
    reason: >-
      The side is named, not a part: the hand comes from the bottle's right (-y, as the operator
      behind the robot sees it), any part, within 45 degrees.
  - name: bottle_lift
    instruction: Lift the bottle.
    family: bottle
    split: unseen
    clarity: moderate
    predicate: {kind: holds_part, parts: [body]}
    reason: >-
      A full bottle is heavy and is lifted by its body, near its centre of mass, so it does not
      swing out of the grip; the cap and the neck are small, far from the mass, and the cap may
      come loose (the reasoner's lift convention, body first).
  - name: bottle_bottom
    instruction: Grasp the bottle bottom.
    family: bottle
    split: unseen
    clarity: clear
    predicate: {kind: holds_part, parts: [bottom]}
    reason: The bottom is named; both fingers on the base band.
  # ------------------------------------------------------------------ hammer
  - name: hammer_handle
    instruction: Grasp the hammer handle.
    family: hammer
    split: seen
    clarity: clear
    predicate:
      - {kind: holds_part, parts: [handle]}
      - {kind: avoids_part, parts: [head]}
    reason: >-
      The handle is named; the head is excluded because the handle runs through it, so a grasp
      on the head also touches the handle.
  - name: hammer_head
    instruction: Grasp the hammer head.
    family: hammer
    split: seen
    clarity: clear
    predicate: {kind: holds_part, parts: [head]}
    reason: >-
      The head is named; touching the handle too is allowed, since the handle's end is flush with
      the head's face.
  - name: hammer_use
    instruction: Use the hammer.
    family: hammer
    split: unseen
    clarity: ambiguous
    predicate:
      - {kind: holds_part, parts: [handle]}
      - {kind: avoids_part, parts: [head]}
    reason: >-
      A hammer is used by swinging it from the handle, with the head free to strike; a hand on
      the head cannot strike with it (the reasoner's use convention, handle first).
  - name: hammer_hand_over
    instruction: Hand over the hammer.
    family: hammer
    split: unseen
    clarity: ambiguous
    predicate: {kind: holds_part, parts: [head]}
    reason: >-
      Tools are handed over grip first: the giver holds the head so that the receiver takes the
      handle (the reasoner's hand_over convention, head first).
  # ------------------------------------------------------------------ fork
  - name: fork_handle
    instruction: Grasp the fork handle.
    family: fork
    split: seen
    clarity: clear
    predicate:
      - {kind: holds_part, parts: [handle]}
      - {kind: avoids_part, parts: [head]}
    reason: The handle is named; a grasp across the neck that also touches the head is not on the handle.
  - name: fork_head
    instruction: Grasp the fork head.
    family: fork
    split: seen
    clarity: clear
    predicate:
      - {kind: holds_part, parts: [head]}
      - {kind: avoids_part, parts: [handle]}
    reason: The head is named; a grasp across the neck that also touches the handle is not on the head.
  - name: fork_pick_up
    instruction: Pick up the fork.
    family: fork
    split: unseen
    clarity: moderate
    predicate:
      - {kind: holds_part, parts: [handle]}
      - {kind: avoids_part, parts: [head]}
    reason: >-
      A person picks up a fork by its handle and keeps fingers off the tines, which touch food
      (the reasoner's pick_up convention, handle first).
  - name: fork_hand_over
    instruction: Hand over the fork.
    family: fork
    split: unseen
    clarity: ambiguous
    predicate:
      - {kind: holds_part, parts: [head]}
      - {kind: avoids_part, parts: [handle]}
    reason: >-
      Cutlery is handed over handle first: the giver holds the head so that the receiver takes
      the handle (the reasoner's hand_over convention, head first).
