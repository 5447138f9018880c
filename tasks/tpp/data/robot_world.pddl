; Thesis appendix A (MWR navigation domain) as a classical domain with action costs, for
; optimal and satisficing classical planners (Fast Downward).  The same two actions as the
; durative listing; a task's precedence constraints (precedes ?before ?task) must all be done
; before the robot moves to the task's landmark (a vacuous condition when there are none).
(define (domain robot-world)
  (:requirements :typing :action-costs :negative-preconditions :universal-preconditions
                 :disjunctive-preconditions)
  (:types waypoint task robot)
  (:predicates
    (at ?r - robot ?w - waypoint)
    (task-at ?t - task ?w - waypoint)
    (task-done ?t - task)
    (robot-base ?w - waypoint)
    (can-move ?from - waypoint ?to - waypoint)
    (precedes ?before - task ?after - task))
  (:functions
    (cost ?from - waypoint ?to - waypoint)
    (total-cost))
  (:action move_to_landmark
    :parameters (?r - robot ?t - task ?from - waypoint ?to - waypoint)
    :precondition (and (at ?r ?from) (task-at ?t ?to) (can-move ?from ?to) (not (task-done ?t))
                       (forall (?p - task) (or (not (precedes ?p ?t)) (task-done ?p))))
    :effect (and (not (at ?r ?from)) (at ?r ?to) (task-done ?t)
                 (increase (total-cost) (cost ?from ?to))))
  (:action move_to_base
    :parameters (?r - robot ?from - waypoint ?to - waypoint)
    :precondition (and (at ?r ?from) (robot-base ?to) (can-move ?from ?to))
    :effect (and (not (at ?r ?from)) (at ?r ?to)
                 (increase (total-cost) (cost ?from ?to)))))
