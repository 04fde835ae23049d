SELECT * FROM (
  -- Curricula: the sum over all 18 tasks of the mean evaluation return after the last CMDP step
  -- (the thesis's "total mean return") and the fraction of tasks with a return > 0, per job;
  -- aggregated over seeds as the thesis does (maximum and standard deviation).
  WITH last AS (
    SELECT j.scale, j.teacher, j.seed, j.job_id, e.mean_return
    FROM jobs j JOIN evals e ON e.job_id = j.job_id AND e.step = j.teacher_steps - 1
    WHERE j.status = 'done' AND j.teacher <> 'none' AND j.transfer = 'policy' AND j.reward = 'source'
      AND (j.teacher <> 'ppo' OR j.observation = 'ptr')
  ), per_job AS (
    SELECT scale, teacher, seed, sum(mean_return) AS total, avg((mean_return > 0)::INT) AS solved
    FROM last GROUP BY ALL
  )
  SELECT scale, teacher, count(*) AS seeds, round(max(total), 3) AS total_max,
         round(stddev_samp(total), 3) AS total_std, round(100 * max(solved)) AS solved_pct
  FROM per_job GROUP BY ALL
  UNION ALL
  -- No curriculum ("None"): each task's own single-task MLP student, best seed per task.
  SELECT scale, 'none (each task alone)', min(seeds), round(sum(best), 3), NULL, round(100 * avg((best > 0)::INT))
  FROM (
    SELECT j.scale, j.task, count(*) AS seeds, max(e.mean_return) AS best
    FROM jobs j JOIN evals e ON e.job_id = j.job_id AND e.task = j.task AND e.step = j.teacher_steps - 1
    WHERE j.status = 'done' AND j.teacher = 'none' AND j.network = 'mlp'
    GROUP BY ALL
  ) GROUP BY scale
) ORDER BY scale, teacher
