; Thesis appendix A, Listing A.1 (MWR navigation domain), for temporal planners such as LPG-td.
; Move to a landmark that holds an undone task, or move back to the base; every move costs the
; Multi-T-RRT* path cost of its landmark pair (cost fluent); unreachable pairs carry no can-move
; fact (the listing's "(< (cost ?a ?b) 1000000)" test, without a numeric precondition).
; One addition to the listing: (task-pending ?t), consumed by the move, so that a task is
; visited once (LPG-td takes no negative preconditions; without it LPG-td revisits landmarks).
(define (domain robot-world)
  (:requirements :typing :durative-actions :fluents)
  (:types waypoint task robot)
  (:predicates
    (at ?r - robot ?w - waypoint)
    (task-at ?t - task ?w - waypoint)
    (task-done ?t - task)
    (task-pending ?t - task)
    (robot-base ?w - waypoint)
    (can-move ?from - waypoint ?to - waypoint))
  (:functions
    (cost ?from - waypoint ?to - waypoint)
    (total-cost))
  (:durative-action move_to_landmark
    :parameters (?r - robot ?t - task ?from - waypoint ?to - waypoint)
    :duration (= ?duration 5)
    :condition (and (at start (at ?r ?from))
                    (at start (task-at ?t ?to))
                    (at start (task-pending ?t))
                    (at start (can-move ?from ?to)))
    :effect (and (at start (not (at ?r ?from)))
                 (at start (not (task-pending ?t)))
                 (at start (increase (total-cost) (cost ?from ?to)))
                 (at end (task-done ?t))
                 (at end (at ?r ?to))))
  (:durative-action move_to_base
    :parameters (?r - robot ?from - waypoint ?to - waypoint)
    :duration (= ?duration 5)
    :condition (and (at start (at ?r ?from))
                    (at start (robot-base ?to))
                    (at start (can-move ?from ?to)))
    :effect (and (at start (not (at ?r ?from)))
                 (at start (increase (total-cost) (cost ?from ?to)))
                 (at end (at ?r ?to)))))
