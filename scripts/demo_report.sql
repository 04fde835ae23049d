-- The single-task students at the end of their last CMDP step: mean evaluation return on their
-- own task, best and spread over seeds (the thesis reports "maximum ± standard deviation").
SELECT j.scale, j.network, j.task,
       count(*)                       AS seeds,
       round(max(e.mean_return), 3)   AS max_return,
       round(stddev_samp(e.mean_return), 3) AS std_return,
       max(j.steps_done * j.student_steps) AS student_steps
FROM jobs j
JOIN evals e ON e.job_id = j.job_id AND e.task = j.task AND e.step = j.teacher_steps - 1
WHERE j.teacher = 'none' AND j.status = 'done'
GROUP BY ALL
ORDER BY j.scale, j.network, j.task
