# The mission of the paper (Algorithms 3 and 4): listen, understand, look up, announce, go.
# Run it:  semnav run trees/mission.yaml --world apartment --say "Hi robot, can you take me to the refrigerator?"
name: mission
description: >
  Listen to the commander, classify the object asked for over the 80 COCO classes, look it
  up in the semantic map D; if it is there say "Found it! Please follow me" and drive to it
  while re-detecting objects, look for it on arrival, then announce arrival; if it is not
  where D had it, D forgets that entry and the robot tries the next one of the label, at
  most `candidates` in all; if it is not in D say so; if the request was not understood ask
  again, at most `listen_attempts` times.
parameters:
  listen_attempts: {type: int, default: 3, description: how many times to ask before giving up}
  listen_timeout_s: {type: float, default: 30.0, description: how long one listen waits for speech}
  candidates: {type: int, default: 3, description: "how many of D's entries of the label to try (one per entry that turns out wrong)"}
  alternatives: {type: int, default: 5, description: "the recogniser's best N transcripts the classifier reads (1: only the best)"}
blackboard:
  heard: {type: str, description: the transcript}
  heard_alternatives: {type: list, description: "the recogniser's best transcripts, best first"}
  speech_end_ns: {type: int, description: when the commander stopped speaking (run clock)}
  target_label: {type: str, description: the COCO class asked for}
  intent_probability: {type: float}
  object_xy: {type: list, description: "[x, y] of the target in map, metres"}
  object_found: {type: bool}
  rejected_xy: {type: list, default: [], description: "[[x, y], ...] of candidates that were not the object or could not be reached"}
  goal: {type: pose, description: the navigation goal pose}
  distance_left_m: {type: float}
  nav_failure: {type: str, description: why navigation last failed}
  recoveries: {type: int, default: 0}
root:
  type: sequence
  name: mission
  memory: true
  children:
    - type: selector
      name: understand the request
      memory: true
      children:
        - type: retry
          name: ask until understood
          attempts: ${listen_attempts}
          child:
            type: selector
            name: listen or ask again
            memory: true
            children:
              - type: sequence
                name: listen and classify
                memory: true
                children:
                  - {type: listen, params: {timeout_s: "${listen_timeout_s}", alternatives: "${alternatives}"}}
                  - {type: classify_intent, params: {alternatives: true}}
              - type: sequence
                name: not understood
                memory: true
                children:
                  - {type: ask_again}
                  - {type: failure, name: listen again}
        - type: sequence
          name: give up listening
          memory: true
          children:
            - {type: announce, name: say giving up, params: {text: "Sorry, I could not understand the request.", wait: true}}
            - {type: failure, name: not understood}
    - type: selector
      name: look up the object
      memory: true
      children:
        - {type: look_up_object}
        - type: sequence
          name: not in the map
          memory: true
          children:
            - {type: announce, name: say not found, params: {text: "Sorry, I could not find the {label} in my map.", wait: true}}
            - {type: failure, name: object not found}
    - {type: announce, name: say found it, params: {text: "Found it! Please follow me."}}
    - type: selector
      name: go to the object
      memory: true
      children:
        - type: retry
          name: try the candidates
          attempts: ${candidates}
          child:
            type: sequence
            name: go to a candidate
            memory: true
            children:
              - {type: check_blackboard, name: a candidate is left, params: {key: object_found, op: truthy}}
              - type: selector
                name: get there and look
                memory: true
                children:
                  - type: sequence
                    name: drive and verify
                    memory: true
                    children:
                      - include: navigate.yaml
                        keys: {target_label: target_label, object_xy: object_xy, goal: goal,
                               distance_left_m: distance_left_m, nav_failure: nav_failure, recoveries: recoveries}
                      - {type: verify_object}
                  - type: sequence
                    name: try another one
                    memory: true
                    children:
                      - {type: look_up_object, name: next candidate, params: {reject_current: true, max_tried: "${candidates}"}}
                      - {type: announce, name: say trying another,
                         params: {text: "That was not it. I know another {label}, please follow me."}}
                      - {type: failure, name: go to the next one}
        - type: sequence
          name: say why
          memory: true
          children:
            - type: selector
              name: the reason
              memory: true
              children:
                - type: sequence
                  name: none of them was it
                  memory: true
                  children:
                    - {type: check_blackboard, name: navigation did not fail, params: {key: nav_failure, op: falsy}}
                    - {type: announce, name: say none found, params: {text: "Sorry, I could not find the {label}.", wait: true}}
                - {type: announce, name: say failed, params: {text: "Sorry, I could not get to the {label}.", wait: true}}
            - {type: failure, name: gave up}
    - {type: announce, name: say arrived, params: {text: "Here is the {label}.", wait: true}}
