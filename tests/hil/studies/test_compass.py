"""The tuner's local stage: a parallel compass search over a box."""

from hil.studies.compass import compass_search, revert_unneeded

BOX = [(0.0, 10.0), (-5.0, 5.0)]


def _bowl(target):
    calls = []

    def evaluate(batch):
        calls.append([list(x) for x in batch])
        return [sum((xi - ti) ** 2 for xi, ti in zip(x, target, strict=True)) for x in batch]
    return evaluate, calls


def test_it_walks_to_the_minimum_one_coordinate_at_a_time():
    evaluate, _ = _bowl([7.3, -1.2])
    x, fx = compass_search(evaluate, [1.0, 4.0], evaluate([[1.0, 4.0]])[0], BOX, budget=400)
    assert abs(x[0] - 7.3) < 0.02 and abs(x[1] + 1.2) < 0.02 and fx < 1e-3


def test_it_stays_inside_the_box_and_within_its_budget():
    evaluate, calls = _bowl([20.0, -9.0])  # the minimum outside: the corner is the best
    x, _ = compass_search(evaluate, [5.0, 0.0], 1e9, BOX, budget=23)
    tried = [p for batch in calls for p in batch]
    assert len(tried) <= 23
    assert all(0.0 <= p[0] <= 10.0 and -5.0 <= p[1] <= 5.0 for p in tried)
    assert x == [10.0, -5.0]


def test_a_point_whose_key_was_tried_is_not_evaluated_again():
    evaluate, calls = _bowl([3.0, 3.0])
    compass_search(evaluate, [0.0, 0.0], 18.0, BOX, budget=200,
                   key=lambda x: (round(x[0]), round(x[1])))  # integers decide the value
    keys = [(round(p[0]), round(p[1])) for batch in calls for p in batch]
    assert len(keys) == len(set(keys)) and (0, 0) not in keys


def test_nothing_better_leaves_the_start():
    evaluate, calls = _bowl([2.0, 2.0])
    x, fx = compass_search(evaluate, [2.0, 2.0], 0.0, BOX, budget=1000)
    assert (x, fx) == ([2.0, 2.0], 0.0) and calls  # it looked, then shrank to nothing


def test_a_moved_value_that_does_not_pay_goes_back_to_the_start():
    def evaluate(batch):  # only the first value matters
        return [(x[0] - 7.0) ** 2 for x in batch]
    x, fx, used = revert_unneeded(evaluate, [7.0, 3.0, 9.0], 0.0, [1.0, 2.0, 9.0])
    assert (x, fx) == ([7.0, 2.0, 9.0], 0.0)
    assert used == 2 + 1  # both moved values tried, then the first again


def test_a_moved_value_that_pays_stays():
    def evaluate(batch):
        return [abs(x[0] - 7.0) + abs(x[1] - 3.0) for x in batch]
    x, fx, _ = revert_unneeded(evaluate, [7.0, 3.0], 0.0, [1.0, 2.0])
    assert (x, fx) == ([7.0, 3.0], 0.0)
